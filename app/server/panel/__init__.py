"""The annotation panel's server side: the versioned annotation store, its REST routes, random
access to a video's frames, and the panel's whole-video Track job."""
