"""Policy networks for NetHack: the paper's CDGPT5 encoder and a small CPU preset."""
