"""The study directory: its file names and formats, written by ``studies`` and read by ``reports``.

One module per format: ``atomic`` (the one way a file is written), ``study_files``
(the directory's names and loading a finished study), ``mcap_log`` (the
trajectory log). Nothing here runs a simulation.
"""
