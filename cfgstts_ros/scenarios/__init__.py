"""Offline scenario runs for dataset generation: ``python -m cfgstts_ros.scenarios run
FILES -o DIR`` writes one MCAP per scenario (record.py), in parallel (__main__.py)."""
