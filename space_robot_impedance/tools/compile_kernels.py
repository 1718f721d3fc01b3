"""Compile (or load from the on-disk cache) every numba kernel of the package.

    compile_kernels

Run once after installing (``make setup`` does), so that no node compiles at start-up; it
prints the time taken. See :mod:`space_robot_impedance.core.kernels`.
"""

from __future__ import annotations

import argparse

from ..core.kernels import compile_all


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    print(f"kernels compiled or loaded in {compile_all():.1f} s")


if __name__ == "__main__":
    main()
