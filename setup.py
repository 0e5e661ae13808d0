"""What goes into the wheel: the packages, and the top-level ``worlds/`` and ``cards/``.

The metadata is in pyproject.toml; this file only says which files the build takes.
``worlds/`` (frozen suites, example worlds) and ``cards/`` (card templates) are the one
committed source of these files; the build maps them into the package as
``navdata/_data/worlds/`` and ``navdata/_data/cards/``, where `navdata.resources` finds
them in an installed wheel (tests/packaging checks both the checkout and the wheel).
"""

from setuptools import find_namespace_packages, setup

SHIPPED = {"navdata._data.worlds": "worlds", "navdata._data.cards": "cards"}
"""Package name in the wheel -> the repository folder it is built from."""

PACKAGES = find_namespace_packages(include=["navdata", "navdata.*", "baselines", "baselines.*"],
                                   exclude=["*.__pycache__"])

setup(
    packages=[*PACKAGES, *SHIPPED],
    package_dir=SHIPPED,
    package_data={"navdata": ["py.typed", "**/*.json", "**/*.md", "**/*.urdf"],
                  **{name: ["**/*"] for name in SHIPPED}},
)
