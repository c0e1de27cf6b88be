from hypothesis import settings

# Property tests are part of CI: the same examples on every run, no example
# database written into the checkout, no per-example deadline on a loaded
# machine.
settings.register_profile("gvgraster", derandomize=True, database=None, deadline=None)
settings.load_profile("gvgraster")
