/// <reference types="vitest/config" />
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { defineConfig, type Plugin } from "vite";
import react from "@vitejs/plugin-react";

// The API docs' pages (/api/docs: Swagger UI, /api/redoc: ReDoc) load these from the dashboard's
// own files, not from a CDN, so they work on a machine without internet.
const API_DOCS_ASSETS: Record<string, string> = {
  "swagger-ui-bundle.js": "swagger-ui-dist/swagger-ui-bundle.js",
  "swagger-ui.css": "swagger-ui-dist/swagger-ui.css",
  "favicon-32x32.png": "swagger-ui-dist/favicon-32x32.png",
  "redoc.standalone.js": "redoc/bundles/redoc.standalone.js",
};

// The one other host ReDoc's bundle asks, for the logo in its footer: an empty image instead.
const REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg";
const EMPTY_SVG = "data:image/svg+xml,%3Csvg xmlns='http://www.w3.org/2000/svg'/%3E";

function apiDocsAssets(): Plugin {
  const require = createRequire(import.meta.url);
  return {
    name: "oni-api-docs-assets",
    apply: "build",
    generateBundle() {
      for (const [name, from] of Object.entries(API_DOCS_ASSETS)) {
        let source: string | Buffer = readFileSync(require.resolve(from));
        if (name === "redoc.standalone.js") {
          const text = source.toString("utf8");
          // A new ReDoc that asks elsewhere must fail the build, not a user's offline page.
          if (text.split(REDOC_LOGO).length !== 2 || /https:\/\/cdn\./.test(text.replace(REDOC_LOGO, ""))) {
            throw new Error(`redoc.standalone.js: expected ${REDOC_LOGO} as its only CDN URL`);
          }
          source = text.replace(REDOC_LOGO, EMPTY_SVG);
        }
        this.emitFile({ type: "asset", fileName: `api-docs/${name}`, source });
      }
    },
  };
}

// Backend (FastAPI) listens here during development; /api is proxied to it.
const BACKEND_URL = "http://127.0.0.1:8000";

export default defineConfig({
  base: "/",
  plugins: [react(), apiDocsAssets()],
  server: {
    proxy: {
      "/api": { target: BACKEND_URL, changeOrigin: true },
    },
  },
  build: {
    outDir: "dist",
    emptyOutDir: true,
  },
  test: {
    environment: "jsdom",
    include: ["src/**/*.test.{ts,tsx}"],
    restoreMocks: true,
    unstubGlobals: true,
  },
});
