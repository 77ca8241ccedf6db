"""Where the examples write files: $ECOTRAJ_EXAMPLE_OUT if set (make test-examples sets a
temporary folder), else ./out."""

import os


def out_dir() -> str:
    path = os.environ.get("ECOTRAJ_EXAMPLE_OUT", "out")
    os.makedirs(path, exist_ok=True)
    return path
