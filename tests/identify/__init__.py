"""Tests of coretray_cli.identify (package marker: test module names stay unique)."""
