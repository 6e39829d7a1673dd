"""What is computed rather than controlled: metrics, paper reproduction."""
