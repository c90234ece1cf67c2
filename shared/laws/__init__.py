"""Control laws: from a formation error to a normalised flight command."""
