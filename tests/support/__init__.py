"""Helpers the tests share: free ports, real subprocesses, waiting on conditions."""
