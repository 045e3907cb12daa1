"""Protocols (frozen dataclasses), the runner, and results files."""

from .specs import PROTOCOLS, Protocol, get_protocol

__all__ = ["PROTOCOLS", "Protocol", "get_protocol"]
