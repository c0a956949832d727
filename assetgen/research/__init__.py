"""Reproductions of the method's paper: its figures (``paper``) and the dominance-function baseline it
compares against (``dominance``). Not part of a bake.

May import: ``head``, ``sample``, ``targets``, ``trajectory``.
"""
