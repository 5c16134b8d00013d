"""Built-in world layouts, authored as vector shapes from the AWS RoboMaker worlds' occupancy maps."""

from __future__ import annotations

from collections.abc import Callable

from explorl.world.layout import Layout
from explorl.world.layouts.aws_bookstore import aws_bookstore
from explorl.world.layouts.aws_house import aws_house

BUILTIN_LAYOUTS: dict[str, Callable[[], Layout]] = {
    "aws_house": aws_house,
    "aws_bookstore": aws_bookstore,
}

__all__ = ["BUILTIN_LAYOUTS", "aws_bookstore", "aws_house"]
