// Vite build of the dashboard into ../static (committed, served by `swarm serve`):
// fixed file names and no source maps, so identical sources give identical bytes.
// `npm run dev` proxies the API and WebSockets to a `swarm serve` on SWARM_ADDR.
import { defineConfig } from "vitest/config";

const target = `http://${process.env.SWARM_ADDR ?? "127.0.0.1:8080"}`;

export default defineConfig({
  base: "/",
  build: {
    outDir: "../static",
    emptyOutDir: true,
    sourcemap: false,
    assetsInlineLimit: 0,
    rolldownOptions: {
      output: {
        entryFileNames: "assets/[name].js",
        chunkFileNames: "assets/[name].js",
        assetFileNames: "assets/[name][extname]",
      },
    },
  },
  server: {
    proxy: {
      "/api": { target, changeOrigin: true },
      "/ws": {
        target,
        ws: true,
        changeOrigin: true,
        configure: (proxy) => {
          // The server refuses a WebSocket from another origin: present its own.
          proxy.on("proxyReqWs", (req) => req.setHeader("origin", target));
        },
      },
    },
  },
  test: {
    include: ["src/**/*.test.ts"],
    environment: "node",
  },
});
