"""MkDocs hook: the reference and results pages, written from the code and the pipeline's
outputs when the site is built (see steerfuse.devtools.docs_reference / docs_results)."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File, Files

from steerfuse.devtools.docs_reference import cli_reference, params_reference
from steerfuse.devtools.docs_results import PAGES, benchmarks_markdown, results_markdown


def on_files(files: Files, config) -> Files:
    root = Path(config["config_file_path"]).resolve().parent
    pages = {
        "reference/cli.md": cli_reference(),
        "reference/params.md": params_reference(root / "params.yaml"),
        "results/benchmarks.md": benchmarks_markdown(root),
    }
    for spec in PAGES:
        text, png = results_markdown(spec, root)
        pages[spec.page] = text
        if png is not None:
            uri = str(Path(spec.page).parent / png.name)
            files.append(File.generated(config, uri, content=png.read_bytes()))
    for uri, text in pages.items():
        files.append(File.generated(config, uri, content=text))
    return files
