"""panotrack's tracker as a library: detection, camera model, tracking, scoring. No web, no global state."""
