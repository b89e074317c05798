"""ShaDDR Studio desktop app (glfw + moderngl + imgui-bundle); talks to the core's worker."""
