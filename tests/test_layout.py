"""The direction of imports: the numerics never load Drake."""

import subprocess
import sys


def test_numerics_import_no_drake():
    code = (
        "import sys\n"
        "import tpdrake.numerics.gmm, tpdrake.numerics.trajectory, tpdrake.numerics.task_model, tpdrake.learner\n"
        "import tpdrake.numerics.demonstrations, tpdrake.files\n"
        "loaded = sorted(m for m in sys.modules if m.split('.')[0] == 'pydrake')\n"
        "print(loaded)\n"
        "sys.exit(1 if loaded else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, f"numerics loaded {result.stdout.strip()}"
