"""Study specs shared by the tests that run studies (test_studies, test_lifecycle).

Imported as a sibling module, as test_docstrings imports test_layers.
"""

#: 12 chunks of 2 short scenarios: a few seconds on two workers, long enough to be killed or signalled
#: mid-run.
STUDY_24 = """\
name = "t24"
seed = 5
runs = 24
horizon = 0.2
chunk_size = 2

[stabilization]  # inside the short horizon
window = 0.05

[initial]
family = "rigid_lean"
com_x = {dist = "normal", mean = 0.0, std = 0.01}

[kicks]
count = 1
window = 0.1
duration = 0.05
"""

#: The smallest study: 4 scenarios, 2 chunks, 50 ms each.
TINY = """\
seed = 1
runs = 4
horizon = 0.05
chunk_size = 2

[stabilization]  # inside the short horizon
window = 0.05

[kicks]
count = 1
window = 0.05
duration = 0.01
"""
