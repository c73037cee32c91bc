"""Campaigns: many independent runs of the three steps, and what they report.

A run, process pools and Dask, the resumable results folder, the comparison
of strategies, summaries and plots.
"""
