"""The benchmark harnesses behind `panotrack bench*` and `scene-recall` (the library never imports them)."""
