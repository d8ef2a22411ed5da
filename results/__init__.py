"""The study directory: its file names and formats, written by ``studies`` and read by ``reports``.

One module per format: ``study_files`` (the directory's names, and loading a
finished study), ``atomic`` (the one way a file is written), ``schema`` (the
results table's columns and dtypes), ``chunks`` (chunk files and their
records), ``assembly`` (chunks into results.parquet, side tables and one
trajectory log), ``manifest`` (manifest.json's fixed layout), ``provenance``
(versions, commit, host), ``directory`` (the guard against mixing studies),
``mcap_log`` (the trajectory log). Nothing here runs a simulation.
"""
