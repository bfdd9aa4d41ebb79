"""``python -m tsfault``."""

from tsfault.cli import entry

if __name__ == "__main__":  # not again in a spawned process (a Dask worker) importing it
    entry()
