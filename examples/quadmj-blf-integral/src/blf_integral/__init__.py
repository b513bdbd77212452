"""Example downstream package: one quadmj controller registered by entry point."""

from blf_integral.controller import BLFWithIntegral

__all__ = ["BLFWithIntegral"]
