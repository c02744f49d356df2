"""Doctests whose example needs an optional package (not a dependency of crackvision) are skipped without it."""

import importlib.util

import pytest

#: doctest (the dotted name of the documented object) -> the package its example imports
OPTIONAL = {"crackvision.measure.MeasureResult.cells_dataframe": "pandas"}


def pytest_collection_modifyitems(items):
    for item in items:
        package = OPTIONAL.get(item.name)
        if package and importlib.util.find_spec(package) is None:
            item.add_marker(pytest.mark.skip(reason=f"the example needs {package} (pip install {package})"))
