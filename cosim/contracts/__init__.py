"""The contracts every package may import: messages (`messages`), the one key table (`keys`),
time (`clock`), errors (`errors`), units (`units`), the lever controller's spec (`spec`) and
the kernels' `njit` (`jit`).

Nothing here imports another package of the project: this is the floor.
"""
