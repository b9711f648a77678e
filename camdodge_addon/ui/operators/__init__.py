"""Operators: thin wrappers that copy settings into API calls and report the result."""
