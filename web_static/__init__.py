"""The browser pages (HTML, CSS, ES modules; no build step). A package only so that the wheel
carries them as package data: the server finds them with importlib.resources."""
