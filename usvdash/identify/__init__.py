"""System identification: manoeuvres, least-squares fits, identified vehicle settings."""
