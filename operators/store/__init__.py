"""What a bake leaves in the file: mesh attributes, texel images, metadata and ownership marks, the
freshness record, the originals of PRT material copies — written and read back here only."""
