"""The one compiled piece: the control tick loop in C (everything else is in pyproject.toml).

controller.py runs the same loop in Python where the extension is missing, so a failed compile
(no C compiler) leaves a working, slower install. The loop needs no MuJoCo headers: it calls
mj_step through an address taken at run time. Floating point as Python's: no fused
multiply-adds, so both loops give the same bits.
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "peg_in_hole.control._tickloop",
            sources=["peg_in_hole/control/_tickloop.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"],
            optional=True,
        )
    ]
)
