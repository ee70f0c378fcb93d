"""Helpers the tests share (never a test module): analytic references, views, CLI runs."""
