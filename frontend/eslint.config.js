// ESLint for the dashboard: the recommended JavaScript and TypeScript rules, and React's rules of
// hooks (a hook called conditionally, or an effect missing a dependency, is a bug tsc cannot see).
import js from "@eslint/js";
import reactHooks from "eslint-plugin-react-hooks";
import tseslint from "typescript-eslint";

export default tseslint.config(
  { ignores: ["dist/", "node_modules/", "src/generated/"] },
  js.configs.recommended,
  ...tseslint.configs.recommended,
  {
    plugins: { "react-hooks": reactHooks },
    rules: {
      // tsc checks names; ESLint's own check knows neither the DOM's nor Node's globals.
      "no-undef": "off",
      "react-hooks/rules-of-hooks": "error",
      "react-hooks/exhaustive-deps": "error",
    },
  },
);
