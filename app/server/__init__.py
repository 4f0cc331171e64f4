"""`panotrack serve`: the FastAPI app (main.py) in rooms: sessions/ (tracker runs and their
stream), panel/ (the annotation panel's routes), view3d/ (the viser scene, its proxy and the
adapter of viser's internals), security/ (token, guard, safe paths), robot/ (live robot outputs,
the bag export); settings.py, deps.py (shared state for the routes), api_models.py (what every
room's response models share) and heap.py at the top (docs/server.md)."""
