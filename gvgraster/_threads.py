"""Work shared by this thread and a second one (the kernels let go of the GIL)."""

import threading
from concurrent.futures import Executor, Future, ThreadPoolExecutor

__all__ = ["share", "second_thread"]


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


def second_thread(threads: int) -> Executor:
    """Where a run makes what it does not wait for at once: a second thread,
    or (``threads`` 1) its own."""
    return ThreadPoolExecutor(max_workers=1) if threads > 1 else _InThread()


class _InThread(Executor):
    """An executor that runs what it is given at once, in the caller's thread."""

    def submit(self, fn, /, *args, **kwargs):
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - the future holds it, as a thread's would
            future.set_exception(exc)
        return future
