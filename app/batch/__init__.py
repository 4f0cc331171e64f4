"""`panotrack batch`: whole datasets on a local process pool or on Ray (docs/batch.md).

inputs.py (what INPUTS expand to), settings.py (what decides the outputs, its fingerprint),
manifest.py (per-input records, resume, temp-file clean-up), task.py (the per-input job and the
worker's model sessions), pool.py (the process pool, threads per worker), ray_runner.py (the
same on Ray; imported only with --ray), report.py (the dataset report), runner.py (one run).
"""
