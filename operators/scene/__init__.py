"""Reading the scene into arrays: evaluated geometry, the World's light, material albedo and gloss, the
surfaces that bounce light. Nothing here writes to the user's data."""
