"""The build step that puts the annotation tools' front-end library (three.js, as annotate/web/package-lock.json
pins it) into the package, so that a pip install needs no npm: see annotate/frontend.py. Everything else is in
pyproject.toml."""

import importlib.util
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def _frontend():
    spec = importlib.util.spec_from_file_location("_shelftote_frontend", HERE / "annotate" / "frontend.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


class BuildPyWithFrontEnd(build_py):
    def run(self):
        super().run()
        fe = _frontend()
        # an editable install serves the source tree's annotate/web; a wheel carries its own copy
        dest = fe.VENDOR if getattr(self, "editable_mode", False) else Path(self.build_lib) / "annotate" / "web" / "vendor" / "three"
        try:
            fe.install(dest)
        except (OSError, ValueError, KeyError) as e:  # the tools say how to fetch it later
            print(f"warning: the annotation front end (three.js) was not installed: {e}; "
                  "run `python -m annotate.frontend`", file=sys.stderr)


setup(cmdclass={"build_py": BuildPyWithFrontEnd})
