"""Wheel tags for a ctypes package that carries a native library: platform-specific (installed
to platlib, tagged with the platform) but independent of the Python version and ABI
(`py3-none-<platform>`). Everything else is in pyproject.toml."""

from setuptools import Distribution, setup
from setuptools.command.bdist_wheel import bdist_wheel


class NativeLibraryDistribution(Distribution):
    def has_ext_modules(self) -> bool:
        # libaero.so is not a Python extension, but it ties the wheel to a platform.
        return True


class PlatformWheel(bdist_wheel):
    def get_tag(self) -> tuple[str, str, str]:
        _python, _abi, platform = super().get_tag()
        return "py3", "none", platform


setup(distclass=NativeLibraryDistribution, cmdclass={"bdist_wheel": PlatformWheel})
