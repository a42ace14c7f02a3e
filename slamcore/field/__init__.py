"""The neural scene field: encodings (one-blob, hash grid backends), decoders with the
activation registry, and the field combining them."""
