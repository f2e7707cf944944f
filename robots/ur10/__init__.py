"""Package data of gufic_bench (pyproject.toml, [tool.setuptools]): this folder is installed as part of the package."""
