import os

os.environ.setdefault("IFO_PROFILE", "quick")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
if "PYTEST_XDIST_WORKER" in os.environ:
    # the suite runs one worker a core (`-n auto`); a worker's torch and MuJoCo threads
    # would only contend with the other workers' for the same cores
    os.environ.setdefault("OMP_NUM_THREADS", "1")
