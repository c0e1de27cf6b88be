from gvgraster.cli import run

run()
