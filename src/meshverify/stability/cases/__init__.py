"""The hard cases, one module each; every module here is imported and registers its case(s)."""
