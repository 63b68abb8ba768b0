import os

os.environ.setdefault("IFO_PROFILE", "quick")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
