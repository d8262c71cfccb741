"""Groot2 interoperability: the running tree as BT.CPP writes it, ``.btlog`` files, the live publisher."""
