ppo:
  advantage: monte_carlo
