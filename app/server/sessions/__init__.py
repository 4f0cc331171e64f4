"""The server's sessions: one tracker run on one source (recorded or live), its frame results and
their views (timeline, panorama JPEG), the REST routes that create and drive them and the
`/ws/tracks` stream."""
