"""Step generators: long work that yields between batches, so that a caller can show
progress or stop (close the generator) there; ``run`` drives one to its end."""


def run(steps):
    """Drive a step generator to its end; returns its value (the StopIteration's)."""
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value
