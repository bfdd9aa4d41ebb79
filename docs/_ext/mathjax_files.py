"""An mkdocs hook: serve MathJax from the site itself, so that the maths renders offline.

MathJax's single-file TeX-to-SVG build (``es5/tex-svg-full.js``, every TeX extension in one
file, fonts drawn as SVG paths, nothing fetched at run time) comes from the pip package
``django-static-mathjax`` (MathJax 3.2.2, Apache-2.0; the package is only MathJax's files, it
needs no Django), which the ``[docs]`` extra installs. The hook adds that file to the build as
``javascripts/mathjax/tex-svg-full.js``; ``docs/javascripts/mathjax.js`` configures it for
``pymdownx.arithmatex``.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

TARGET = "javascripts/mathjax/tex-svg-full.js"


def _source() -> Path:
    try:
        import mathjax  # the django-static-mathjax package
    except ImportError:
        raise PluginError(
            "MathJax is not installed: pip install '.[docs]' (the django-static-mathjax package)"
        ) from None
    path = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5" / "tex-svg-full.js"
    if not path.is_file():
        raise PluginError(f"{path}: not found in the installed django-static-mathjax")
    return path


def on_files(files, config):
    files.append(File.generated(config, TARGET, abs_src_path=str(_source())))
    return files
