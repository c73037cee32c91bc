"""Campaigns: many independent runs of the three steps, and what they report.

Modules, bottom to top: :mod:`~tpdrake.campaign.summaries` (results.json's
summary, the comparison, summary.md) and :mod:`~tpdrake.campaign.plots` (the
figures); :mod:`~tpdrake.campaign.run` (one run, and ``CampaignError``);
:mod:`~tpdrake.campaign.pools` (this process, worker processes or Dask);
:mod:`~tpdrake.campaign.folder` (the resumable results folder);
:mod:`~tpdrake.campaign.campaign` (``run_campaign``: ``tpdrake evaluate``)
and :mod:`~tpdrake.campaign.comparison` (``run_comparison``: ``tpdrake
compare``). This file imports none of them, so a command that needs one
name (say ``summaries.REFERENCE_STRATEGY``) loads no more.
"""
