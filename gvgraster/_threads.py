"""Work shared by this thread and a second one (the kernels let go of the GIL)."""

import threading

__all__ = ["share"]


def share(make, keys, executor):
    """{key: make(key)} for ``keys``, taken in their order by this thread
    and, given an ``executor``, by one of its threads too. What each key
    gives does not depend on which thread made it."""
    todo, done, lock = list(reversed(keys)), {}, threading.Lock()

    def take():
        while True:
            with lock:
                if not todo:
                    return
                key = todo.pop()
            done[key] = make(key)

    helper = None if executor is None else executor.submit(take)
    take()
    if helper is not None and not helper.cancel():  # (one that never started, behind other work, has nothing to do)
        helper.result()
    return done
