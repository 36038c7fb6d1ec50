"""Reproduction of the paper on the single joint module: claims and figures."""
