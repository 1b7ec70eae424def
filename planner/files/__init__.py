"""Run folders and file safety: `PlanFolder` (folder.py), the one reader and writer of a run folder, over
safe reading (safe_read.py), atomic writes (atomic.py), the manifest and lock (run_manifest.py), plan.json
(plan_file.py), and the on-disk cache of slow, fully determined values (disk_cache.py)."""
