"""The closed loops and what runs and judges them.

Plant and controller wired as one Drake Diagram, the disturbances fed to it,
the fall monitor that judges a run and the batched simulator that runs many.
"""
