"""The formation controller: one process per drone, following its master's pose."""
