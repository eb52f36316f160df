"""The paper's experiments and extra studies, as functions that return tables."""
