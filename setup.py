"""The package mapping that pyproject.toml cannot express: the repository keeps its folders at the
top (app/, pipeline/, web_static/), the distribution installs them under one name, `panotrack`
(panotrack.app, panotrack.pipeline, panotrack.web_static), so that no top-level `app` or
`pipeline` lands in site-packages. Everything else is in pyproject.toml."""
from setuptools import find_packages, setup

FOLDERS = {"panotrack": "panotrack", "panotrack.pipeline": "pipeline", "panotrack.app": "app",
           "panotrack.web_static": "web_static"}

packages = []
for name, folder in FOLDERS.items():
    packages.append(name)
    packages += [f"{name}.{sub}" for sub in find_packages(folder)]

setup(
    packages=packages,
    package_dir=FOLDERS,
    # the pages the server serves (found through importlib.resources, installed or not)
    package_data={"panotrack.web_static": ["*.html", "*.css", "js/package.json", "js/**/*.js"]},
)
