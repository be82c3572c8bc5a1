"""The contracts every package may import: messages (`messages`), the one key table (`keys`),
time (`clock`), errors (`errors`), units (`units`) and the lever controller's spec (`spec`).

Nothing here imports another package of the project: this is the floor.
"""
