"""Scenario texts the scenario tests edit."""

from __future__ import annotations

import scenarios

BASE = scenarios.load("gutmann").text
"""The shipped ``gutmann`` scenario's TOML text."""
