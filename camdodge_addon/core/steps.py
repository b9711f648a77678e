"""Step generators: long work that yields between batches, so that a caller can show
progress or stop (close the generator) there; ``run`` drives one to its end, ``relabel``
re-yields one's steps as another's."""


def run(steps):
    """Drive a step generator to its end; returns its value (the StopIteration's)."""
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value


def relabel(steps, step):
    """Re-yield each value of the step generator ``steps`` as ``step(*value)``; returns its
    value. Closing this closes ``steps`` too (a cancelled caller: it takes its work back)."""
    try:
        while True:
            try:
                value = next(steps)
            except StopIteration as finished:
                return finished.value
            yield step(*value)
    finally:
        steps.close()
